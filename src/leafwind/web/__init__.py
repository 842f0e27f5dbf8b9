"""Package data of the live web page (``leafwind export -o scene.html``, docs/web.md):
``leafwind-wind.js`` (the runtime, an ES module), ``page.html`` (the page's template) and
three.js's module files, vendored from the npm package at
:data:`leafwind.export.web.THREE_VERSION` with its LICENSE under ``three/``."""
