"""A convolutional network by direct loops, the reference of the numpy im2col forward pass
(``core.landmarks.cnn.forward``) in the corner, outline and face-verifier tests."""

import numpy as np


def slow_forward(convs, hidden, out, x):
    """convs: [(w (O, C, 3, 3), b (O,)), ...]; hidden, out: (W, b) dense layers; x (N, H, W)
    one-channel inputs.  Each convolution 3x3 with zero padding, ReLU, 2x2 max pooling; then
    PyTorch's (C, H, W) flattening, the hidden layer with ReLU and the output layer.  Returns
    (N, outputs) float64."""
    result = []
    for image in x:
        a = image[None].astype(np.float64)                  # (C, H, W)
        for w, b in convs:
            w = np.asarray(w, np.float64)
            c, h, wd = a.shape
            p = np.zeros((c, h + 2, wd + 2))
            p[:, 1:-1, 1:-1] = a
            conv = np.zeros((len(w), h, wd))
            for o in range(len(w)):
                for i in range(h):
                    for j in range(wd):
                        conv[o, i, j] = np.sum(p[:, i:i + 3, j:j + 3] * w[o]) + b[o]
            conv = np.maximum(conv, 0)
            a = conv.reshape(len(w), h // 2, 2, wd // 2, 2).max(axis=(2, 4))
        v = np.maximum(hidden[0] @ a.ravel() + hidden[1], 0)
        result.append(out[0] @ v + out[1])
    return np.array(result)
