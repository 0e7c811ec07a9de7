--set x.i=7;y.vd=[1,2];x.c=a
x:
  s: hello
