"""ARMAR-6 as the thesis' author's code loads it (armar6_front.urdf): its limits; the capsules are robots/armar6's."""
