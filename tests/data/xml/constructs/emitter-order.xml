<scene version="3.0.0">
    <!-- the environment between two point lights: Mitsuba picks light samples by the
         order of the emitters in the file (then the shapes' area lights); OBJ quads,
         which both renderers triangulate as Mitsuba's obj reader does -->
    <integrator type="path"><integer name="max_depth" value="3"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="0, 2, -4" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
    </sensor>
    <emitter type="point">
        <point name="position" x="-1" y="2" z="-1"/>
        <rgb name="intensity" value="4, 3, 2"/>
    </emitter>
    <shape type="obj">
        <string name="filename" value="../common/meshes/quad.obj"/>
        <transform name="to_world"><rotate x="1" angle="90"/><translate y="3"/></transform>
        <emitter type="area"><rgb name="radiance" value="2"/></emitter>
    </shape>
    <emitter type="constant"><rgb name="radiance" value="0.3, 0.4, 0.5"/></emitter>
    <emitter type="point">
        <point name="position" x="1" y="1" z="-2"/>
        <rgb name="intensity" value="2, 3, 4"/>
    </emitter>
    <shape type="obj">
        <string name="filename" value="../common/meshes/quad.obj"/>
        <transform name="to_world"><scale value="3"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="twosided"><bsdf type="diffuse"/></bsdf>
    </shape>
</scene>
