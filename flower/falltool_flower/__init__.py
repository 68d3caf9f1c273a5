"""falltool's federated autoencoder training as a Flower App."""
