"""Stages 3-6 of the paper: the eye and mouth corners and the nose tip in the 200x200 crop,
and the face's other inner points (the descent), optionally refined by a small network
(``cnn``, on by default); ``points`` names them."""
