"""Verification: ``dvf check`` runs every solver on the catalogue of stiff and extreme
cases (:mod:`.catalogue`, ``docs/model.md``'s last section) and says which pass."""
