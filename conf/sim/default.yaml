# MuJoCo stereo driving simulator; every field is in ipr_exp.sim.config.SimConfig.
# Resolution, session counts and frame counts come from the profile.
