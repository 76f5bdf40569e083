<scene version="3.0.0">
    <!-- refused: the converter has no hair BSDF -->
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <film type="hdrfilm">
            <integer name="width" value="8"/>
            <integer name="height" value="8"/>
        </film>
    </sensor>
    <shape type="rectangle">
        <bsdf type="hair"/>
    </shape>
    <emitter type="constant"/>
</scene>
