"""The web application (``handlfd ui``): see, correct, relocate and run a demonstration.

:mod:`handlfd.ui.session` is the application without the web (usable from
Python and tested on its own); :mod:`handlfd.ui.app` puts it in the browser
with viser (the ``ui`` extra, imported only when the application starts).
"""
