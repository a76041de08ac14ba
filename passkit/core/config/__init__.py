"""What a render is configured by: device profiles (:mod:`.profile`) and settings resolution (:mod:`.settings`)."""
