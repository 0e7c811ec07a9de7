x.d: 1
x.i: 2.5
