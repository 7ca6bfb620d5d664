"""The closed-loop simulator: scenario files, the reference, sensing, the loop.

The scenario (:mod:`.config`) stops here: :mod:`.adapters` turns it into the lower layers'
own parameter dataclasses.
"""
