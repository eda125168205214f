# The paper's 24 COIL-100 objects and their canonical poses (object: turntable angle in degrees).
# Source: the paper authors' published code (github.com/3lis/neuro-circ-latent); the paper text names
# the objects, not these angles.
obj5: 0
obj10: 165
obj14: 0
obj16: 35
obj23: 320
obj28: 245
obj32: 0
obj41: 135
obj43: 140
obj44: 60
obj48: 0
obj51: 35
obj53: 140
obj54: 35
obj59: 0
obj60: 20
obj61: 0
obj72: 0
obj73: 110
obj74: 355
obj79: 55
obj89: 0
obj97: 180
obj99: 0
