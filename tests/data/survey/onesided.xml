<scene version="3.0.0">
    <!-- a one-sided diffuse plane inside a mask (opacity 1), seen from behind and lit
         from the camera's side: Mitsuba renders its back black, the converter makes a
         mask's base two-sided (with a warning), so the conversion check must stop a
         run that uses this file -->
    <integrator type="path">
        <integer name="max_depth" value="3"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="0, 0, -3" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
        <film type="hdrfilm">
            <integer name="width" value="8"/>
            <integer name="height" value="8"/>
        </film>
    </sensor>
    <shape type="rectangle">
        <bsdf type="mask">
            <float name="opacity" value="1"/>
            <bsdf type="diffuse">
                <rgb name="reflectance" value="0.8, 0.8, 0.8"/>
            </bsdf>
        </bsdf>
    </shape>
    <emitter type="point">
        <point name="position" x="0" y="0" z="-1"/>
        <rgb name="intensity" value="2, 2, 2"/>
    </emitter>
    <emitter type="constant">
        <rgb name="radiance" value="0.1, 0.1, 0.1"/>
    </emitter>
</scene>
