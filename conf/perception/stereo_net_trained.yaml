# The learned-stereo net as a perception function for experiment=stereo_accuracy:
#   ipr-exp experiment=stereo_accuracy perception@stereo_accuracy.perception=stereo_net_trained
# By default F of the committed default-profile weights (trained on simulated City
# sessions, 320x240, 64 px range); point checkpoint at a member file (.pt) or at a
# Lightning checkpoint of your own run (intermediate/<profile>/stereo_uncertainty/
# stereo_net/member0/last.ckpt).
_target_: ipr_exp.perception.trained_stereo.TrainedStereoNet
checkpoint: ${paths.root}/weights/stereo_net/default/member0.pt
device: cpu
