"""The doll of Red Light, Green Light: the light schedule and the node that announces it."""
