<?xml version="1.0" encoding="utf-8"?>
<!-- a scene in Mitsuba 0.6's format: camelCase parameter names, which Mitsuba 3's
     parser upgrades (fovAxis, nearClip, farClip, maxDepth, rrDepth, flipNormals) -->
<scene version="0.6.0">
    <integrator type="path">
        <integer name="maxDepth" value="3"/>
        <integer name="rrDepth" value="2"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="35"/>
        <string name="fovAxis" value="y"/>
        <float name="nearClip" value="0.5"/>
        <float name="farClip" value="50"/>
        <transform name="toWorld">
            <lookat origin="0, 1, -4" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
        <film type="hdrfilm">
            <integer name="width" value="12"/>
            <integer name="height" value="8"/>
        </film>
    </sensor>
    <shape type="rectangle">
        <transform name="toWorld"><rotate x="1" angle="90"/></transform>
        <boolean name="flipNormals" value="true"/>
        <bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.4, 0.6"/></bsdf></bsdf>
    </shape>
    <emitter type="constant"><rgb name="radiance" value="0.5"/></emitter>
</scene>
