"""Every operator id and bone name of the add-on, in one place."""

ADD_MANNEQUIN = "ergoreach.add_mannequin"

#: The seven-angle chain (Rigify's human names) and the locked rest of the body.
SPINE = "spine"
CLAVICLE = "shoulder.R"
UPPER_ARM = "upper_arm.R"
FOREARM = "forearm.R"
HAND = "hand.R"
PANEL_CATEGORY = "ErgoReach"
IMPORT_TRIAL = "ergoreach.import_trial"
FIT_WEIGHTS = "ergoreach.fit_weights"
BAKE_REACH = "ergoreach.bake_reach"
SAVE_STRATEGY = "ergoreach.save_strategy"
EXPORT_STRATEGIES = "ergoreach.export_strategies"
IMPORT_STRATEGIES = "ergoreach.import_strategies"
SHOW_ACTION = "ergoreach.show_action"
CLI_COMMAND = "ergoreach"
