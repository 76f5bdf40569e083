<scene version="3.0.0">
    <!-- a small box in the manner of the Cornell box files: includes, a <path> folder
         for the meshes, OBJ walls, spectral reflectances and emission, far_clip -->
    <path value="../common"/>
    <default name="spp" value="8"/>
    <default name="res" value="16"/>
    <include filename="fragments/base.xml"/>
    <include filename="fragments/bsdfs.xml"/>
    <emitter type="area" id="light-emitter">
        <spectrum name="radiance" value="400:0, 500:8, 600:15.6, 700:18.4"/>
    </emitter>
    <include filename="fragments/shapes.xml"/>
</scene>
