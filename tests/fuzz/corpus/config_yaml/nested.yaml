x:
  d: 0.25
  f: -1.5e3
  i: 20
  i64: -9007199254740993
  u64: 18446744073709551615
  b: true
  s: "text with: colon"
  vd: [1, 2.5, -3]
  vi: [1, 2, 3]
  c: b
y: {d: .inf, f: nan, b: no}
