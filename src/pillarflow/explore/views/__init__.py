"""One module per view of ``pillarflow explore``; each exposes ``build(ctx) -> (title, layout)``."""
