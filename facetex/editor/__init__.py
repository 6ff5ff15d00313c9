"""The browser editor (a front end, layer 9)."""
