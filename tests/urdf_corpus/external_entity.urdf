<?xml version="1.0"?>
<!-- fault: external entity (XXE) -->
<!DOCTYPE robot [
  <!ENTITY xxe SYSTEM "file:///etc/passwd">
]>
<robot name="xxe">
  <link name="base">&xxe;</link>
</robot>
