<scene version="3.0.0">
    <!-- an OBJ mesh lit by a point light, seen by a sensor without fov (Mitsuba's 50 mm) -->
    <sensor type="perspective">
        <transform name="to_world">
            <lookat origin="0.3, 0.3, 3" target="0.3, 0.3, 0" up="0, 1, 0"/>
        </transform>
        <film type="hdrfilm">
            <integer name="width" value="16"/>
            <integer name="height" value="12"/>
        </film>
    </sensor>
    <shape type="obj" id="tetra">
        <string name="filename" value="../../tetra.obj"/>
        <bsdf type="twosided"><bsdf type="diffuse"/></bsdf>
    </shape>
    <emitter type="point">
        <point name="position" x="0" y="1" z="3"/>
        <rgb name="intensity" value="5"/>
    </emitter>
</scene>
