# The paper's sensitivity-study length: 30 epochs instead of 200.
optim:
  epochs: 30
