"""What several layers share, below perception: error distributions and mixture math,
checkpoint I/O, the member and seed conventions, the SLAM comparison's method names.
Nothing here imports a layer above it."""
