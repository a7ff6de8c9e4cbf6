"""The controls a user changes: one per parameter (`controls`, `typed_input`), the
Controllers folder, presets and files, playback and the Plots tab's view. Imports
every folder below: `app.panels`, `app.sharing`, `app.views`, `app.runtime`.
"""
