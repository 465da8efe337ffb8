# IPr as a method of the learned-stereo experiment (src/ipr_exp/methods/ipr.py): the pixel
# introspection net(s) of `introspection` (schedule.introspection_members seeds), trained on
# the labeler's errors of F. IPr-Ensemble rows on the splits in ensemble_splits (the paper
# shows it out of distribution); batch: frames per inference pass.
_target_: ipr_exp.methods.ipr.IPr
ensemble_splits: [ood_test]
batch: 4
