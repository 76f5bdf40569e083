<scene version="3.0.0">
    <!-- two area lights on mesh files: Mitsuba's parser merges the meshes (its merge
         shape) and lists their emitters in its own order, not the file's; the light
         sample picks the emitter by that order -->
    <integrator type="path"><integer name="max_depth" value="3"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="60"/>
        <transform name="to_world">
            <lookat origin="0, 3, -4" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
    </sensor>
    <shape type="obj">
        <string name="filename" value="../common/meshes/quad.obj"/>
        <transform name="to_world"><scale value="0.5"/><rotate x="1" angle="90"/><translate x="-1" y="2"/></transform>
        <emitter type="area"><rgb name="radiance" value="6, 2, 1"/></emitter>
    </shape>
    <shape type="obj">
        <string name="filename" value="../common/meshes/quad.obj"/>
        <transform name="to_world"><scale value="0.3"/><rotate x="1" angle="90"/><translate x="1.2" y="1.5"/></transform>
        <emitter type="area"><rgb name="radiance" value="1, 3, 9"/></emitter>
    </shape>
    <shape type="obj">
        <string name="filename" value="../common/meshes/quad.obj"/>
        <transform name="to_world"><scale value="3"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="twosided"><bsdf type="diffuse"/></bsdf>
    </shape>
</scene>
