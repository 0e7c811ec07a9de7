# The paper's sensitivity-study length (digest §1.6): 30 epochs instead of 200.
optim:
  epochs: 30
