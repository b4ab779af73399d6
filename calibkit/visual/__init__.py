"""Visual checks: meshcat scenes and matplotlib figures."""
