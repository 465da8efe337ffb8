"""Training helpers shared by Lightning modules: trainer settings, crop datasets, fitting."""
