"""What leaves a tab: settings and view in the URL (`links`), the address bar and Copy
link (`page_link`), the download buttons and what they write (`downloads`, `export`),
and the replay page (`replay_page`, which `python -m app.replay` writes too). Imports
`sims`, `app.runtime` and `app.views`.
"""
