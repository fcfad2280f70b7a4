<?xml version="1.0"?>
<!-- fault: no link at all -->
<robot name="empty_robot">
</robot>
