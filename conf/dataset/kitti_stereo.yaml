# KITTI stereo 2012 / 2015: ipr-exp experiment=stereo_accuracy dataset=kitti_stereo
# dataset.root=DIR, DIR the benchmark's training/ folder (or the folder holding it):
# 2015 image_2/ image_3/ disp_occ_0/ calib_cam_to_cam/, 2012 image_0/ image_1/ disp_occ/
# calib/. Splits are pair ids ("000000", "0000*").
name: kitti_stereo
format: kitti_stereo
# what reads a split: (root, patterns, split) -> sequences; point it at your own to read
# another layout without touching the pipeline
loader:
  _target_: ipr_exp.data.kitti_stereo.load_kitti_stereo_split
  _partial_: true
root: ???
generate: false
train: []
id_test: ["*"]
ood_test: []
