<scene version="3.0.0">
    <!-- a bare (one-sided) diffuse wall whose front (normal +z) faces away from the
         camera and the light: seen from behind, Mitsuba renders it black; the floor
         (twosided) is lit -->
    <integrator type="path"><integer name="max_depth" value="3"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="0, 1, -4" target="0, 0.5, 0" up="0, 1, 0"/>
        </transform>
    </sensor>
    <emitter type="point">
        <point name="position" x="0.5" y="2" z="-3"/>
        <rgb name="intensity" value="10"/>
    </emitter>
    <shape type="obj">
        <string name="filename" value="../common/meshes/quad.obj"/>
        <transform name="to_world"><translate y="1"/></transform>
        <bsdf type="diffuse"/>
    </shape>
    <shape type="obj">
        <string name="filename" value="../common/meshes/quad.obj"/>
        <transform name="to_world"><scale value="3"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="twosided"><bsdf type="diffuse"/></bsdf>
    </shape>
</scene>
