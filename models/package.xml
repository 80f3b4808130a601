<?xml version="1.0"?>
<package format="2">
  <name>saros</name>
  <version>0.1.0</version>
  <description>
    SAROS chaser satellite with its TRR arm, and the target satellite with
    its berthing handle (SDFormat). Numbers and frames: chaser-spec.md.
  </description>
  <maintainer email="saros@example.invalid">saros_drake developers</maintainer>
  <license>BSD-3-Clause</license>
</package>
