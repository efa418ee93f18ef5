"""Every operator id and bone name of the add-on, in one place."""

ADD_MANNEQUIN = "ergoreach.add_mannequin"

#: The seven-angle chain (Rigify's human names) and the locked rest of the body.
SPINE = "spine"
CLAVICLE = "shoulder.R"
UPPER_ARM = "upper_arm.R"
FOREARM = "forearm.R"
HAND = "hand.R"
#: The left arm's chain: the right one mirrored, with the same seven angles (MODEL.md: the left
#: arm is the right-arm model in the frame mirrored x -> -x).
CLAVICLE_L = "shoulder.L"
UPPER_ARM_L = "upper_arm.L"
FOREARM_L = "forearm.L"
HAND_L = "hand.L"
#: Which hand reaches: bone chain ``...R`` or its mirror ``...L``.
HANDS = ("RIGHT", "LEFT")
#: The head's bones, turned by the gaze.
NECK = "neck"
HEAD = "head"
PANEL_CATEGORY = "ErgoReach"
IMPORT_TRIAL = "ergoreach.import_trial"
FIT_WEIGHTS = "ergoreach.fit_weights"
BAKE_REACH = "ergoreach.bake_reach"
SAVE_STRATEGY = "ergoreach.save_strategy"
EXPORT_STRATEGIES = "ergoreach.export_strategies"
IMPORT_STRATEGIES = "ergoreach.import_strategies"
LOAD_STRATEGY_MODEL = "ergoreach.load_strategy_model"
EXPORT_REACH = "ergoreach.export_reach"
DESIGN_CHECK = "ergoreach.design_check"
SHOW_ACTION = "ergoreach.show_action"
SHOW_ANGLE_CURVES = "ergoreach.show_angle_curves"
REMOVE_TRIAL = "ergoreach.remove_trial"
LOAD_ROM = "ergoreach.load_range_of_motion"
SAVE_ROM = "ergoreach.save_range_of_motion"
RESET_ROM = "ergoreach.reset_range_of_motion"
ASSESS_ACTION = "ergoreach.assess_action"
ADD_REACH_ENVELOPE = "ergoreach.add_reach_envelope"
CLI_COMMAND = "ergoreach"
APPLY_TO_CHARACTER = "ergoreach.apply_to_character"
