"""What leaves a tab: settings and view in the URL (`links`), the address bar and Copy
link (`page_link`), the download buttons and what they write (`downloads`, `export`).
Imports `sims`, `app.runtime`, `app.views` and `app.replay`.
"""
