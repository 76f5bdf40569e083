<scene version="3.0.0">
    <shape type="obj" id="light">
        <string name="filename" value="meshes/quad.obj"/>
        <transform name="to_world">
            <scale value="0.25"/>
            <rotate x="1" angle="90"/>
            <translate y="0.99"/>
        </transform>
        <ref id="white"/>
        <ref id="light-emitter"/>
    </shape>
    <shape type="obj" id="floor">
        <string name="filename" value="meshes/quad.obj"/>
        <transform name="to_world"><rotate x="1" angle="-90"/><translate y="-1"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="obj" id="ceiling">
        <string name="filename" value="meshes/quad.obj"/>
        <transform name="to_world"><rotate x="1" angle="90"/><translate y="1"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="obj" id="back">
        <string name="filename" value="meshes/quad.obj"/>
        <transform name="to_world"><rotate y="1" angle="180"/><translate z="1"/></transform>
        <ref name="bsdf" id="white"/>
    </shape>
    <shape type="obj" id="left">
        <string name="filename" value="meshes/quad.obj"/>
        <transform name="to_world"><rotate y="1" angle="-90"/><translate x="1"/></transform>
        <ref id="red"/>
    </shape>
    <shape type="obj" id="right">
        <string name="filename" value="meshes/quad.obj"/>
        <transform name="to_world"><rotate y="1" angle="90"/><translate x="-1"/></transform>
        <ref id="green"/>
    </shape>
</scene>
