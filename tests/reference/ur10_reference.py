# An independent reference for the UR10 of data/raw/ur10-ipa-b (Series B), with
# scipy least_squares (MINPACK lm, numeric Jacobian): nominal D-H + Kabsch base, the
# geometric fit of 25 parameters on a seeded 2/3 and its held-out error, three
# gravity-compliance terms, and the orientation study quoted in the README.
#   python3 tests/reference/ur10_reference.py   (numpy, scipy)
import numpy as np, csv, sys
from scipy.optimize import least_squares
rows=[]
with open(__import__('os').path.join(__import__('os').path.dirname(__file__), '../../data/raw/ur10-ipa-b/measurements_joint_configurations.csv'), encoding='utf-8', newline='') as f:
    r=csv.reader(f, delimiter=';')
    head=next(r)
    for line in r:
        rows.append([float(x.replace(',','.')) for x in line])
A=np.array(rows); h={n:i for i,n in enumerate(head)}
Q=A[:,[h[n] for n in ['shoulder_pan_joint','shoulder_lift_joint','elbow_joint','wrist_1_joint','wrist_2_joint','wrist_3_joint']]]
P=A[:,[h['measurement_x'],h['measurement_y'],h['measurement_z']]]
n=len(Q)
rng=np.random.default_rng(0); perm=rng.permutation(n); ni=int(round(n*2/3)); I=perm[:ni]; V=perm[ni:]
d=[127.3,0,0,163.941,115.7,92.2]; a=[0,-612.0,-572.3,0,0,0]; al=np.radians([90,0,0,90,-90,0]); th=np.zeros(6)
def dh(t,d,a,al):
    ct,st,ca,sa=np.cos(t),np.sin(t),np.cos(al),np.sin(al)
    z=np.zeros_like(t); o=np.ones_like(t)
    return np.stack([np.stack([ct,-st*ca,st*sa,a*ct],-1),np.stack([st,ct*ca,-ct*sa,a*st],-1),np.stack([z,sa+z,ca+z,d+z],-1),np.stack([z,z,z,o],-1)],-2)
def rot(rx,ry,rz):
    cx,sx,cy,sy,cz,sz=np.cos(rx),np.sin(rx),np.cos(ry),np.sin(ry),np.cos(rz),np.sin(rz)
    Rx=np.array([[1,0,0],[0,cx,-sx],[0,sx,cx]]);Ry=np.array([[cy,0,sy],[0,1,0],[-sy,0,cy]]);Rz=np.array([[cz,-sz,0],[sz,cz,0],[0,0,1]])
    return Rx@Ry@Rz
def unpack(x):
    base=x[0:6]; dhp=x[6:30].reshape(6,4); tool=x[30:33]
    return base,dhp,tool
def fk(x,Q,comp=None):
    base,dhp,tool=unpack(x)
    T=np.broadcast_to(np.eye(4),(len(Q),4,4)).copy()
    for k in range(6):
        t=Q[:,k]+dhp[k,0]
        if comp is not None:
            if k==1: t=t+comp[0]*np.cos(Q[:,1])+comp[1]*np.cos(Q[:,1]+Q[:,2])
            if k==2: t=t+comp[2]*np.cos(Q[:,1]+Q[:,2])
        T=T@dh(t,dhp[k,1]+0*t,dhp[k,2]+0*t,dhp[k,3]+0*t)
    p=(T[:,:3,:3]@tool)+T[:,:3,3]
    R=rot(*base[3:]); return p@R.T+base[:3]
x0=np.zeros(33); x0[6:30]=np.column_stack([th,d,a,al]).ravel(); x0[30:33]=[0,0,93.0]
# kabsch start for base
pm=fk(x0,Q[I]); pc=pm.mean(0); mc=P[I].mean(0)
H=(pm-pc).T@(P[I]-mc); U,S,Vt=np.linalg.svd(H); D=np.diag([1,1,np.sign(np.linalg.det(Vt.T@U.T))]); R=Vt.T@D@U.T
# R as Rx Ry Rz intrinsic: R = Rx(a)Ry(b)Rz(c)
b=np.arcsin(R[0,2]); aa=np.arctan2(-R[1,2],R[2,2]); c=np.arctan2(-R[0,1],R[0,0])
x0[3:6]=[aa,b,c]; x0[0:3]=mc-R@pc
print('nominal+kabsch train mean', np.linalg.norm(fk(x0,Q[I])-P[I],axis=1).mean())
# free set: base 6, dh 24 minus d1,th1 (idx 6+0*4+1, 6+0), d2,d3 (6+4+1, 6+8+1), th6,d6,a6,al6 (6+20..23) -> tool keeps 3
fixed={6+0,6+1,6+4+1,6+8+1,6+20,6+21,6+22,6+23}
free=[i for i in range(33) if i not in fixed]
print('free', len(free))
def res(xf,idx,comp=False):
    x=x0.copy(); x[free]=xf[:len(free)]
    c=xf[len(free):] if comp else None
    return (fk(x,Q[idx],c)-P[idx]).ravel()
# nominal with base from a fit of base + tool only
s=least_squares(lambda xf: res(xf,I), x0[free], method='lm', xtol=1e-15, ftol=1e-15, gtol=1e-15)
x=x0.copy(); x[free]=s.x
e=np.linalg.norm(fk(x,Q[V])-P[V],axis=1)
print('geometric: train rms', np.sqrt(np.mean(s.fun**2)), 'verify mean', e.mean(), 'nfev', s.nfev)
s2=least_squares(lambda xf: res(xf,I,True), np.concatenate([s.x,np.zeros(3)]), method='lm', xtol=1e-15, ftol=1e-15, gtol=1e-15)
x=x0.copy(); x[free]=s2.x[:len(free)]
e2=np.linalg.norm(fk(x,Q[V],s2.x[len(free):])-P[V],axis=1)
print('compliance: verify mean', e2.mean(), 'comp', s2.x[len(free):])
# --- orientation: measured T-Mac rotation vs the model's flange rotation
x=x0.copy(); x[free]=s.x
def fkR(x,Q):
    base,dhp,tool=unpack(x)
    T=np.broadcast_to(np.eye(4),(len(Q),4,4)).copy()
    for k in range(6):
        t=Q[:,k]+dhp[k,0]
        T=T@dh(t,dhp[k,1]+0*t,dhp[k,2]+0*t,dhp[k,3]+0*t)
    return rot(*base[3:])@T[:,:3,:3]
Rf=fkR(x,Q)
E=np.radians(A[:,[h['measurement_rx'],h['measurement_ry'],h['measurement_rz']]])
def rx(a): return np.array([[1,0,0],[0,np.cos(a),-np.sin(a)],[0,np.sin(a),np.cos(a)]])
def ry(a): return np.array([[np.cos(a),0,np.sin(a)],[0,1,0],[-np.sin(a),0,np.cos(a)]])
def rz(a): return np.array([[np.cos(a),-np.sin(a),0],[np.sin(a),np.cos(a),0],[0,0,1]])
from scipy.spatial.transform import Rotation as Rot
for conv in ['XYZ','xyz','ZYX','zyx']:
    Rm=Rot.from_euler(conv,E).as_matrix()
    D=np.einsum('nji,njk->nik',Rf,Rm)  # Rf^T Rm: the tool rotation, should be constant
    Rt=Rot.from_matrix(D).mean().as_matrix()
    ang=np.degrees(np.linalg.norm(Rot.from_matrix(np.einsum('ij,njk->nik',Rt.T,D)).as_rotvec(),axis=1))
    print(conv,'median',np.median(ang),'p80',np.percentile(ang,80),'share>1deg',np.mean(ang>1),'max',ang.max())
Rm=Rot.from_euler('XYZ',E).as_matrix()
D=np.einsum('nji,njk->nik',Rf,Rm); Rt=Rot.from_matrix(D).mean().as_matrix()
res=Rot.from_matrix(np.einsum('ij,njk->nik',Rt.T,D)).as_rotvec(); ang=np.degrees(np.linalg.norm(res,axis=1))
bad=ang>1
print('bad rows', bad.sum())
ryd=np.degrees(E[:,1]); rxd=np.degrees(E[:,0]); rzd=np.degrees(E[:,2])
print('ry of bad: median', np.median(ryd[bad]), 'good', np.median(ryd[~bad]))
print('|ry| bad min/max', np.abs(ryd[bad]).min(), np.abs(ryd[bad]).max())
# residual axis direction in tool frame for bad
print('mean residual rotvec (deg) bad', np.degrees(res[bad]).mean(0), 'std', np.degrees(res[bad]).std(0))
# relation with joints
for k,n in enumerate(['q1','q2','q3','q4','q5','q6']):
    print(n, 'bad mean', np.degrees(Q[bad,k]).mean().round(1), 'good mean', np.degrees(Q[~bad,k]).mean().round(1))
# consecutive clusters?
idx=np.where(bad)[0]; print('bad runs', np.sum(np.diff(idx)>1)+1, 'first', idx[:20])
# angle magnitude vs residual rotation about tool z?
print('residual about measured z (deg) bad mean', (np.degrees(np.einsum('nij,nj->ni',Rm,res))[bad]).mean(0))
S=A[:,[h['measurement_std_rx'],h['measurement_std_ry'],h['measurement_std_rz']]]
print('std_r (deg) bad median', np.median(S[bad],0), 'good', np.median(S[~bad],0))
# line of sight: from tracker (origin) to the probe; angle between probe z (and x,y) and -sight
sight=-P/np.linalg.norm(P,axis=1)[:,None]
for k,n in enumerate('xyz'):
    c=np.degrees(np.arccos(np.clip(np.einsum('ni,ni->n',Rm[:,:,k],sight),-1,1)))
    print('angle probe',n,'to tracker: bad', np.median(c[bad]).round(1), 'good', np.median(c[~bad]).round(1))
print('corr ang vs std_rx', np.corrcoef(ang,S[:,0])[0,1].round(3), 'vs std_ry', np.corrcoef(ang,S[:,1])[0,1].round(3))
# run structure: goal poses
G=A[:,1:7]; 
same=np.all(np.abs(np.diff(G,axis=0))<1e-9,axis=1)
print('rows sharing the goal of the previous row', same.sum())
# --- weights: the point std alone, and added in quadrature to the machine's sigma
Sd=A[:,[h['measurement_std_x'],h['measurement_std_y'],h['measurement_std_z']]]
for label,sig in [('point std',Sd),('sqrt(std^2+0.02^2)',np.sqrt(Sd**2+0.02**2))]:
    def resw(xf,idx):
        x=x0.copy(); x[free]=xf
        return ((fk(x,Q[idx])-P[idx])/sig[idx]).ravel()
    s3=least_squares(lambda xf: resw(xf,I), x0[free], method='lm', xtol=1e-15, ftol=1e-15, gtol=1e-15)
    x=x0.copy(); x[free]=s3.x
    e=np.linalg.norm(fk(x,Q[V])-P[V],axis=1)
    print('weighted by',label,': verify mean', e.mean(), 'reduced chi2', (s3.fun**2).sum()/(len(s3.fun)-25))
