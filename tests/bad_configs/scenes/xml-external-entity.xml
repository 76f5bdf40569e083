<?xml version="1.0"?>
<!DOCTYPE scene [<!ENTITY x SYSTEM "file:///etc/passwd">]>
<scene version="3.0.0"><string name="x" value="&x;"/></scene>
