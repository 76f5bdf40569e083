<scene version="3.0.0">
    <!-- values Mitsuba converts: conductor presets, named IORs, spectra by wavelength,
         plus a $name in a type= attribute, named references, an emitter and a sampler
         defined by id, and a moment integrator around a path -->
    <default name="metal" value="conductor"/>
    <default name="inner" value="path"/>
    <sampler type="independent" id="smp">
        <integer name="sample_count" value="4"/>
    </sampler>
    <integrator type="moment">
        <integrator type="$inner">
            <integer name="max_depth" value="3"/>
        </integrator>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="60"/>
        <transform name="to_world">
            <lookat origin="0, 0, -6" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
        <ref id="smp"/>
        <film type="hdrfilm">
            <integer name="width" value="8"/>
            <integer name="height" value="8"/>
        </film>
    </sensor>
    <bsdf type="$metal" id="gold">
        <string name="material" value="Au"/>
    </bsdf>
    <bsdf type="roughconductor" id="copper">
        <string name="material" value="Cu"/>
        <string name="distribution" value="ggx"/>
    </bsdf>
    <bsdf type="conductor" id="aluminium">
        <string name="material" value="Al"/>
    </bsdf>
    <bsdf type="dielectric" id="water">
        <string name="int_ior" value="water"/>
        <string name="ext_ior" value="air"/>
    </bsdf>
    <bsdf type="dielectric" id="glass"/>
    <bsdf type="twosided" id="white">
        <bsdf type="diffuse">
            <spectrum name="reflectance" value="400:0.2, 550:0.6, 700:0.9"/>
        </bsdf>
    </bsdf>
    <emitter type="area" id="lamp">
        <spectrum name="radiance" value="400:1, 550:2, 700:3"/>
    </emitter>
    <shape type="sphere" id="s-gold">
        <point name="center" x="-2" y="0" z="0"/>
        <float name="radius" value="0.5"/>
        <ref name="bsdf" id="gold"/>
    </shape>
    <shape type="sphere" id="s-copper">
        <point name="center" x="-1" y="0" z="0"/>
        <float name="radius" value="0.5"/>
        <ref name="bsdf" id="copper"/>
    </shape>
    <shape type="sphere" id="s-aluminium">
        <point name="center" x="0" y="0" z="0"/>
        <float name="radius" value="0.5"/>
        <ref id="aluminium"/>
    </shape>
    <shape type="sphere" id="s-water">
        <point name="center" x="1" y="0" z="0"/>
        <float name="radius" value="0.5"/>
        <ref id="water"/>
    </shape>
    <shape type="sphere" id="s-glass">
        <point name="center" x="2" y="0" z="0"/>
        <float name="radius" value="0.5"/>
        <ref id="glass"/>
    </shape>
    <shape type="rectangle" id="s-lamp">
        <transform name="to_world">
            <rotate x="1" angle="90"/>
            <translate y="2"/>
        </transform>
        <ref id="white"/>
        <ref id="lamp"/>
    </shape>
    <emitter type="point" id="bulb">
        <point name="position" x="0" y="3" z="-3"/>
        <spectrum name="intensity" value="400:5, 700:7"/>
    </emitter>
</scene>
