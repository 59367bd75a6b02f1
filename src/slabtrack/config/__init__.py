"""Layer 3: reads a user's configuration, checks it against the schema and builds the parameter objects of the layers below."""
