<scene version="3.0.0">
    <!-- a sphere inside a shapegroup, instanced: Mitsuba intersects the analytic sphere
         in the instance's object space, the converter flattens instances into
         world-space triangle meshes (a sphere tessellated); the conversion check swaps
         the instance for the flattened copies and must then find the same paths -->
    <integrator type="path">
        <integer name="max_depth" value="3"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world">
            <lookat origin="0, 0, -3" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
        <film type="hdrfilm">
            <integer name="width" value="8"/>
            <integer name="height" value="8"/>
        </film>
    </sensor>
    <shape type="shapegroup" id="group">
        <shape type="sphere">
            <float name="radius" value="0.8"/>
            <bsdf type="diffuse">
                <rgb name="reflectance" value="0.8, 0.8, 0.8"/>
            </bsdf>
        </shape>
    </shape>
    <shape type="instance">
        <ref id="group"/>
    </shape>
    <emitter type="point">
        <point name="position" x="0" y="1" z="-2"/>
        <rgb name="intensity" value="4, 4, 4"/>
    </emitter>
    <emitter type="constant">
        <rgb name="radiance" value="0.1, 0.1, 0.1"/>
    </emitter>
</scene>
