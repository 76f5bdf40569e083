<scene version="3.0.0">
    <!-- to_uv with a scale and a translation of (u, v), on a checkerboard and a bitmap -->
    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="0, 0, -3" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
    </sensor>
    <shape type="rectangle" id="checker">
        <transform name="to_world"><translate x="-1.1"/></transform>
        <bsdf type="twosided"><bsdf type="diffuse">
            <texture type="checkerboard" name="reflectance">
                <rgb name="color0" value="0.9, 0.5, 0.1"/>
                <rgb name="color1" value="0.1, 0.2, 0.3"/>
                <transform name="to_uv">
                    <scale x="2" y="3"/>
                    <translate value="-.5, -.25, 0"/>
                </transform>
            </texture>
        </bsdf></bsdf>
    </shape>
    <shape type="rectangle" id="bitmap">
        <transform name="to_world"><translate x="1.1"/></transform>
        <bsdf type="twosided"><bsdf type="diffuse">
            <texture type="bitmap" name="reflectance">
                <string name="filename" value="tex.png"/>
                <transform name="to_uv">
                    <translate x="0.3" y="0.7"/>
                    <scale value="1.5"/>
                </transform>
            </texture>
        </bsdf></bsdf>
    </shape>
    <emitter type="constant"/>
</scene>
