"""The public face of HSV vision (``modsoccer.vision.extract(image) -> Percept``): the module
:mod:`modsoccer.perception.vision` itself, under the name the public contract gives it.
"""

import sys

from modsoccer.perception import vision

sys.modules[__name__] = vision
