"""The live view's parts: channels and their thinning, the plant services, the server."""
