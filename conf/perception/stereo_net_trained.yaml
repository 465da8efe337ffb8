# The trained learned-stereo net as a perception function for experiment=stereo_accuracy:
#   ipr-exp experiment=stereo_accuracy perception@stereo_accuracy.perception=stereo_net_trained
# (train it first with experiment=stereo_uncertainty, or point checkpoint at your own).
_target_: ipr_exp.perception.stereo_net.TrainedStereoNet
checkpoint: ${paths.work_dir}/stereo_uncertainty/stereo_net/member0/last.ckpt
device: cpu
