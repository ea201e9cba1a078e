"""Build the part models (body, face, hands) from the CC0 MakeHuman assets."""
