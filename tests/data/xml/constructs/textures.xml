<scene version="3.0.0">
    <!-- 8-bit textures Mitsuba decodes (JPEG, BMP; sRGB unless raw) and a to_uv given
         as a 4x4 matrix whose action on (u, v) is a scale -->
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
    <shape type="rectangle" id="jpeg">
        <transform name="to_world"><translate x="-1.1"/></transform>
        <bsdf type="twosided">
            <bsdf type="diffuse">
                <texture type="bitmap" name="reflectance" id="tex-jpeg">
                    <string name="filename" value="tex.jpg"/>
                    <transform name="to_uv">
                        <matrix value="8 0 0 0 0 8 0 0 0 0 8 0 0 0 0 1"/>
                    </transform>
                </texture>
            </bsdf>
        </bsdf>
    </shape>
    <shape type="rectangle" id="bmp">
        <transform name="to_world"><translate x="1.1"/></transform>
        <bsdf type="twosided">
            <bsdf type="diffuse">
                <texture type="bitmap" name="reflectance" id="tex-bmp">
                    <string name="filename" value="tex.bmp"/>
                    <boolean name="raw" value="true"/>
                </texture>
            </bsdf>
        </bsdf>
    </shape>
    <emitter type="constant"/>
</scene>
