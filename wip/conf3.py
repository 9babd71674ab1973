import numpy as np, sys
sys.path.insert(0, "/tmp/wt2")
from mjsponge.sponge import lattice, shapes
for snap in (0.5,):
  rng = np.random.default_rng(0)
  lattice.SNAP = snap
  res = {}
  for kind, make, n in (("box", lambda: shapes.box(rng.uniform(0.008, 0.05, 3)), 60),
                        ("cyl", lambda: shapes.cylinder(rng.uniform(0.015,0.05), rng.uniform(0.008,0.05)), 20),
                        ("sph", lambda: shapes.sphere(rng.uniform(0.02,0.05)), 20),
                        ("cap", lambda: shapes.capsule(rng.uniform(0.015,0.04), rng.uniform(0.0,0.04)), 20),
                        ("ell", lambda: shapes.ellipsoid(rng.uniform(0.02,0.05,3)), 20)):
    rs, mv, err = [], 1, 0
    for k in range(n):
      sh = make()
      try: lat = lattice.build(sh, 0.01)
      except ValueError as e: err += 1; continue
      rs.append(lat.tet_volume()/sh.volume); mv = min(mv, lat.volumes.min()/(1e-6/12))
    rs = np.array(rs)
    print(f"snap {snap} {kind}: V ratio min {rs.min():.4f} max {rs.max():.4f} median {np.median(rs):.4f}  min tet vol {mv:.3f} inverted cases {err}")
import warp as wp
wp.config.quiet = True
def boxmesh(h, rot):
  v = np.array([[sx,sy,sz] for sx in (-1,1) for sy in (-1,1) for sz in (-1,1)])*h
  f = []
  # faces of the cube by hull
  from itertools import product
  quads = [(0,1,3,2),(4,6,7,5),(0,4,5,1),(2,3,7,6),(0,2,6,4),(1,5,7,3)]
  for a,b,c,d in quads: f += [(a,b,c),(a,c,d)]
  f = np.array(f)
  vv = v @ rot.T
  tri = vv[f]; n = np.cross(tri[:,1]-tri[:,0], tri[:,2]-tri[:,0]); out = np.einsum("ij,ij->i", n, tri.mean(1)) < 0
  f[out] = f[out][:, ::-1]
  return vv, f
def icosphere(r, k):
  t=(1+5**.5)/2; v=np.array([[-1,t,0],[1,t,0],[-1,-t,0],[1,-t,0],[0,-1,t],[0,1,t],[0,-1,-t],[0,1,-t],[t,0,-1],[t,0,1],[-t,0,-1],[-t,0,1]],float)
  f=np.array([[0,11,5],[0,5,1],[0,1,7],[0,7,10],[0,10,11],[1,5,9],[5,11,4],[11,10,2],[10,7,6],[7,1,8],[3,9,4],[3,4,2],[3,2,6],[3,6,8],[3,8,9],[4,9,5],[2,4,11],[6,2,10],[8,6,7],[9,8,1]])
  v/=np.linalg.norm(v,axis=1,keepdims=True)
  for _ in range(k):
    vl=list(v); cache={}; nf=[]
    def mid(a,b):
      key=(min(a,b),max(a,b))
      if key not in cache:
        m=(v[a]+v[b]); vl.append(m/np.linalg.norm(m)); cache[key]=len(vl)-1
      return cache[key]
    for a,b,c in f:
      ab,bc,ca=mid(a,b),mid(b,c),mid(c,a); nf += [[a,ab,ca],[b,bc,ab],[c,ca,bc],[ab,bc,ca]]
    v=np.array(vl); f=np.array(nf)
  return v*r, f
rng = np.random.default_rng(1)
lattice.SNAP = 0.5
for k in range(8):
  h = rng.uniform(0.01, 0.04, 3)
  q = np.linalg.qr(rng.normal(size=(3,3)))[0] if k % 2 else np.eye(3)
  v, f = boxmesh(h, q)
  sh = shapes.mesh(v, f, "cpu")
  lat = lattice.build(sh, 0.01)
  d = np.abs(sh.distance(lat.rest[lat.surface_nodes]))
  print("box mesh", np.round(h*100,2), "rotated" if k%2 else "", f"V ratio {lat.tet_volume()/sh.volume:.4f} min tet {lat.volumes.min()/(1e-6/12):.3f} surf dist max/l {d.max()/0.01:.4f}")
for r in (0.03, 0.04):
  v, f = icosphere(r, 4)
  sh = shapes.mesh(v, f, "cpu")
  lat = lattice.build(sh, 0.01)
  d = np.abs(sh.distance(lat.rest[lat.surface_nodes]))
  print("icosphere", r, f"V ratio {lat.tet_volume()/sh.volume:.4f} min tet {lat.volumes.min()/(1e-6/12):.3f} surf dist max/l {d.max()/0.01:.4f}")
print("shapes with sharp features, rotated")
for k in range(6):
  h = rng.uniform(0.01, 0.04, 3)
  q = np.linalg.qr(rng.normal(size=(3,3)))[0]
  v, f = boxmesh(h, q)
  sh = shapes.mesh(v, f, "cpu")
  lat = lattice.build(sh, 0.01)
  d = np.abs(sh.distance(lat.rest[lat.surface_nodes]))
  print("box mesh", np.round(h*100,2), f"V ratio {lat.tet_volume()/sh.volume:.4f} min tet {lat.volumes.min()/(1e-6/12):.3f} surf dist max/l {d.max()/0.01:.4f} p99 {np.percentile(d,99)/0.01:.4f} frac>1% {(d>1e-4).mean():.3f}")
