<scene version="3.0.0">
    <!-- transforms that Mitsuba's scene writer would round: a 1.8e-7 translation (below
         its 1e-6 threshold), a scale uniform within 1e-6, and a sensor matrix it would
         write as a lookat -->
    <integrator type="path"><integer name="max_depth" value="2"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world">
            <lookat origin="0.3, 2.1, -4.7" target="0.01, 0.2, 0.03" up="0.1, 1, 0"/>
        </transform>
    </sensor>
    <emitter type="constant"><rgb name="radiance" value="1"/></emitter>
    <shape type="obj">
        <string name="filename" value="../common/meshes/quad.obj"/>
        <boolean name="face_normals" value="false"/>
        <transform name="to_world">
            <matrix value="0.614046 0.614047 0 -1.78814e-07 -0.614047 0.614046 0 2.08616e-07 0 0 0.868393 1.02569 0 0 0 1"/>
            <translate z="0.01"/>
        </transform>
        <bsdf type="twosided"><bsdf type="diffuse"/></bsdf>
    </shape>
</scene>
