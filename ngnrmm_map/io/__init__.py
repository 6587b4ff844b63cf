"""Reading and writing: result folders (one complete run each) and checks of written files."""
