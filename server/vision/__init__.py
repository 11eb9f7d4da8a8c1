"""The service's vision: settings -> perception.vision pipeline, and the image-quality model files."""
