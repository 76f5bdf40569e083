<scene version="3.0.0">
    <bsdf type="diffuse" id="white">
        <spectrum name="reflectance" value="400:0.343, 450:0.758, 500:0.747, 550:0.744, 600:0.74, 650:0.727, 700:0.737"/>
    </bsdf>
    <bsdf type="diffuse" id="red">
        <spectrum name="reflectance" value="400:0.04, 500:0.058, 550:0.063, 600:0.287, 650:0.61, 700:0.642"/>
    </bsdf>
    <bsdf type="diffuse" id="green">
        <spectrum name="reflectance" value="400:0.092, 500:0.285, 520:0.472, 550:0.373, 600:0.16, 700:0.159"/>
    </bsdf>
</scene>
