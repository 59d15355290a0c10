"""Names grit gives the parts it adds to every hand's model (the floating base and the wrist target)."""

ROOT_JOINT = "hand_root"  # the free joint of the floating hand (its body has the same name)
WRIST_SITE = "wrist"
WRIST_TARGET = "wrist_target"  # the mocap body the wrist is welded to
WRIST_WELD = "wrist_weld"
DIGITS = ("palm", "thumb", "index", "middle", "ring", "little")
