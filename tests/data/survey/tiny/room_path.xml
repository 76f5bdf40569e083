<scene version="3.0.0">
    <!-- a floor, a back wall and a ceiling light (flattened cubes) and a sphere: renders on
         both renderers; the cubes and the sphere are approximated (the converter's own
         triangles, a tessellated sphere) -->
    <integrator type="path">
        <integer name="max_depth" value="4"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world">
            <lookat origin="0, 1, 3.5" target="0, 0.6, 0" up="0, 1, 0"/>
        </transform>
        <film type="hdrfilm">
            <integer name="width" value="8"/>
            <integer name="height" value="8"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <shape type="cube">
        <transform name="to_world">
            <scale x="2" y="0.01" z="2"/>
        </transform>
        <bsdf type="twosided">
            <bsdf type="diffuse">
                <rgb name="reflectance" value="0.7, 0.5, 0.3"/>
            </bsdf>
        </bsdf>
    </shape>
    <shape type="cube">
        <transform name="to_world">
            <scale x="2" y="2" z="0.01"/>
            <translate z="-1.5"/>
        </transform>
        <bsdf type="twosided">
            <bsdf type="diffuse">
                <rgb name="reflectance" value="0.3, 0.6, 0.4"/>
            </bsdf>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="0.3" y="0.5" z="0"/>
        <float name="radius" value="0.4"/>
        <bsdf type="twosided">
            <bsdf type="diffuse">
                <rgb name="reflectance" value="0.8, 0.8, 0.8"/>
            </bsdf>
        </bsdf>
    </shape>
    <shape type="cube">
        <transform name="to_world">
            <scale x="0.6" y="0.01" z="0.6"/>
            <translate y="2"/>
        </transform>
        <bsdf type="twosided">
            <bsdf type="diffuse"/>
        </bsdf>
        <emitter type="area">
            <rgb name="radiance" value="6, 6, 5"/>
        </emitter>
    </shape>
</scene>
