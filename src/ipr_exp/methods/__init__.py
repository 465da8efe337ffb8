"""Uncertainty methods of the learned-stereo experiment: one interface, IPr among them."""
