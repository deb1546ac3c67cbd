
"use strict";
(function(){
const S=JSON.parse(document.getElementById("scene-data").textContent);
function f32(b){const s=atob(b),n=s.length,u=new Uint8Array(n);for(let i=0;i<n;i++)u[i]=s.charCodeAt(i);
return new Float32Array(u.buffer);}
const V=S.variants.map(v=>{const o=Object.assign({},v);
for(const k of["t","caps","joints","offset","pa","po","force","d","ee","ref","emergency"])o[k]=f32(v[k]);
o.k=v.radius.length;o.m=v.obstacles.length;o.J=v.joint_radius.length;
o.clouds=v.obstacles.map(s=>s.kind==="cloud"?f32(s.points):null);return o;});
const ARM=[[74,111,165],[96,125,139],[61,90,140],[120,144,156]],JOINT=[84,96,112],OBST=[232,119,34],
GREEN="#2e7d32",AMBER="#f9a825",RED="#d32f2f",FORCE="#8e24aa",REF="#2f9e8f",TRAIL="#1f4e9c";
const layers={arm:true,obstacles:true,distance:true,force:true,path:true,trail:true,ground:true,hud:true};
let t=0,playing=false,last=null,speed=1,mode="*";
const lo=S.bounds[0],hi=S.bounds[1],center=[0,1,2].map(i=>0.5*(lo[i]+hi[i]));
const diag=Math.hypot(hi[0]-lo[0],hi[1]-lo[1],hi[2]-lo[2])||1;
const FOV=35*Math.PI/180,FIT=[];for(let i=0;i<S.fit.length;i+=4)FIT.push(S.fit.slice(i,i+4));
function home(){return{az:S.view[0]*Math.PI/180,el:S.view[1]*Math.PI/180,zoom:1,pan:[0,0,0]};}
let cam=home();
const $=id=>document.getElementById(id);
$("title").textContent=S.title||"elbowroom replay";
const desc=v=>v.robot+" \u00b7 "+v.controller+" \u00b7 "+v.plant+" plant",same=V.every(v=>desc(v)===desc(V[0]));
$("meta").textContent=(same?desc(V[0]):V.map(v=>v.name+": "+desc(v)).join(" | "))+
V.filter(v=>v.error).map(v=>" | "+v.name+" stopped: "+v.error).join("")+" \u00b7 elbowroom "+S.version;
// ---------------------------------------------------------------- vectors
const sub=(a,b)=>[a[0]-b[0],a[1]-b[1],a[2]-b[2]],add=(a,b)=>[a[0]+b[0],a[1]+b[1],a[2]+b[2]];
const mul=(a,s)=>[a[0]*s,a[1]*s,a[2]*s],dot=(a,b)=>a[0]*b[0]+a[1]*b[1]+a[2]*b[2];
const cross=(a,b)=>[a[1]*b[2]-a[2]*b[1],a[2]*b[0]-a[0]*b[2],a[0]*b[1]-a[1]*b[0]];
const norm=a=>{const n=Math.hypot(a[0],a[1],a[2])||1;return[a[0]/n,a[1]/n,a[2]/n];};
const fin=a=>isFinite(a[0])&&isFinite(a[1])&&isFinite(a[2]);
function rgb(c,s){const f=x=>Math.max(0,Math.min(255,Math.round(s>0?x+(255-x)*s:x*(1+s))));
return"rgb("+f(c[0])+","+f(c[1])+","+f(c[2])+")";}
// --------------------------------------------------------------- sampling
function frameAt(v,time){const T=v.t,F=T.length;if(F<2||time<=T[0])return[0,0];
if(time>=T[F-1])return[F-1,0];let a=0,b=F-1;while(b-a>1){const c=(a+b)>>1;if(T[c]<=time)a=c;else b=c;}
return[a,(time-T[a])/(T[b]-T[a])];}
function vec(arr,stride,off,i,fr,F){const p=i*stride+off,out=[arr[p],arr[p+1],arr[p+2]];
if(fr>0&&i+1<F){const q=p+stride;for(let j=0;j<3;j++)out[j]+=(arr[q+j]-out[j])*fr;}return out;}
function scal(arr,stride,off,i,fr,F){let x=arr[i*stride+off];
if(fr>0&&i+1<F)x+=(arr[(i+1)*stride+off]-x)*fr;return x;}
// ------------------------------------------------------------------ views
const views=[];
function buildViews(){const box=$("views");box.innerHTML="";views.length=0;
const list=mode==="*"?V:V.filter(v=>v.name===mode);
box.style.gridTemplateColumns="repeat("+Math.min(list.length,3)+",1fr)";
for(const v of list){const div=document.createElement("div");div.className="view";
const c=document.createElement("canvas"),hud=document.createElement("div");hud.className="hud";
div.appendChild(c);div.appendChild(hud);box.appendChild(div);views.push({v,c,hud,div});attach(c);}
render();}
function camera(W,H){const ce=Math.cos(cam.el),back=[ce*Math.cos(cam.az),ce*Math.sin(cam.az),Math.sin(cam.el)];
const f=mul(back,-1),r=norm(cross(f,[0,0,1])),u=cross(r,f),tv=Math.tan(FOV/2),th=tv*W/H;
const fitD=tg=>{let D=0;for(const c of FIT){const d=sub(c,tg),z=dot(d,f)-c[3];
D=Math.max(D,(Math.abs(dot(d,r))+c[3])/th-z,(Math.abs(dot(d,u))+c[3])/tv-z);}return D;};
let tg=center,D=fitD(tg);const e0=add(tg,mul(back,D));let x0=1e9,x1=-1e9,y0=1e9,y1=-1e9;
for(const c of FIT){const d=sub(c,e0),z=dot(d,f);if(z<1e-6)continue;const sx=dot(d,r)/z,sy=dot(d,u)/z,sr=c[3]/z;
x0=Math.min(x0,sx-sr);x1=Math.max(x1,sx+sr);y0=Math.min(y0,sy-sr);y1=Math.max(y1,sy+sr);}
if(x1>x0){tg=add(tg,add(mul(r,0.5*(x0+x1)*D),mul(u,0.5*(y0+y1)*D)));D=fitD(tg);}
const dist=1.04*D/cam.zoom,eye=add(add(tg,cam.pan),mul(back,dist)),Fp=0.5*H/tv;
return{eye,f,r,u,W,H,Fp,dist,light:norm(add(add(mul(u,0.6),mul(r,-0.45)),mul(f,-0.65))),
p(x){const d=sub(x,eye),z=dot(d,f);return[W/2+dot(d,r)*Fp/z,H/2-dot(d,u)*Fp/z,z];}};}
// ------------------------------------------------------------ primitives
function capsule(L,C,a,b,rad,col,alpha,pieces){const A=C.p(a),B=C.p(b);if(A[2]<1e-3||B[2]<1e-3)return;
let nx=-(B[1]-A[1]),ny=B[0]-A[0];const nl=Math.hypot(nx,ny);
if(nl<1e-9){nx=-0.7071;ny=-0.7071;}else{nx/=nl;ny/=nl;if(nx+ny>0){nx=-nx;ny=-ny;}}
const n=Math.max(1,pieces);
for(let i=0;i<n;i++){const s0=i===0?0:(i-0.02)/n,s1=i===n-1?1:(i+1.02)/n,capA=i===0,capB=i===n-1;
const pa=add(a,mul(sub(b,a),s0)),pb=add(a,mul(sub(b,a),s1));
const P=C.p(pa),Q=C.p(pb),ra=rad*C.Fp/P[2],rb=rad*C.Fp/Q[2];
L.push({z:0.5*(P[2]+Q[2]),draw(g){const mx=0.5*(P[0]+Q[0]),my=0.5*(P[1]+Q[1]),R=0.5*(ra+rb);
const gr=g.createLinearGradient(mx+nx*R,my+ny*R,mx-nx*R,my-ny*R);
gr.addColorStop(0,rgb(col,0.55));gr.addColorStop(0.4,rgb(col,0));gr.addColorStop(1,rgb(col,-0.5));
g.globalAlpha=alpha;g.fillStyle=gr;g.beginPath();
const q=[[P[0]+nx*ra,P[1]+ny*ra],[Q[0]+nx*rb,Q[1]+ny*rb],[Q[0]-nx*rb,Q[1]-ny*rb],[P[0]-nx*ra,P[1]-ny*ra]];
const area=(q[1][0]-q[0][0])*(q[2][1]-q[0][1])-(q[2][0]-q[0][0])*(q[1][1]-q[0][1]);
if(area<0)q.reverse();g.moveTo(q[0][0],q[0][1]);for(let j=1;j<4;j++)g.lineTo(q[j][0],q[j][1]);g.closePath();
if(capA){g.moveTo(P[0]+ra,P[1]);g.arc(P[0],P[1],ra,0,2*Math.PI);}
if(capB){g.moveTo(Q[0]+rb,Q[1]);g.arc(Q[0],Q[1],rb,0,2*Math.PI);}
g.fill("nonzero");g.globalAlpha=1;}});}}
function sphere(L,C,c,rad,col,alpha,outline){const P=C.p(c);if(P[2]<1e-3)return;const R=rad*C.Fp/P[2];
L.push({z:P[2],draw(g){const gr=g.createRadialGradient(P[0]-0.35*R,P[1]-0.4*R,0.08*R,P[0],P[1],R);
gr.addColorStop(0,rgb(col,0.6));gr.addColorStop(0.55,rgb(col,0));gr.addColorStop(1,rgb(col,-0.45));
g.globalAlpha=alpha;g.fillStyle=gr;g.beginPath();g.arc(P[0],P[1],R,0,2*Math.PI);g.fill();
if(outline){g.strokeStyle=rgb(col,-0.6);g.lineWidth=1;g.stroke();}g.globalAlpha=1;}});}
function mesh(L,C,s,off,col,alpha){const V=s.vertices.map(p=>add(p,off));
for(const f of s.faces){let n=cross(sub(V[f[1]],V[f[0]]),sub(V[f[2]],V[f[0]]));const ln=Math.hypot(...n);if(ln<1e-12)continue;n=mul(n,1/ln);
let c=[0,0,0];for(const q of f)c=add(c,V[q]);c=mul(c,1/f.length);if(dot(n,sub(C.eye,c))<=0)continue;
const pts=f.map(q=>C.p(V[q]));if(pts.some(P=>P[2]<1e-3))continue;const sh=0.55*Math.max(0,dot(n,C.light))-0.35;
L.push({z:C.p(c)[2],draw(g){g.globalAlpha=alpha;g.fillStyle=rgb(col,sh);g.beginPath();g.moveTo(pts[0][0],pts[0][1]);
for(let q=1;q<pts.length;q++)g.lineTo(pts[q][0],pts[q][1]);g.closePath();g.fill();g.globalAlpha=1;}});}}
function box(L,C,s,off,col,alpha){const c=add(s.center,off),R=s.R,h=s.half;
const ax=[0,1,2].map(i=>[R[0][i],R[1][i],R[2][i]]);
for(let i=0;i<3;i++)for(const sg of[-1,1]){const n=mul(ax[i],sg),fc=add(c,mul(n,h[i]));
if(dot(n,sub(C.eye,fc))<=0)continue;const j=(i+1)%3,k=(i+2)%3;
const pts=[[1,1],[1,-1],[-1,-1],[-1,1]].map(([p,q])=>C.p(add(fc,add(mul(ax[j],p*h[j]),mul(ax[k],q*h[k])))));
if(pts.some(P=>P[2]<1e-3))continue;const sh=0.55*Math.max(0,dot(n,C.light))-0.35;
L.push({z:C.p(fc)[2],draw(g){g.globalAlpha=alpha;g.fillStyle=rgb(col,sh);g.beginPath();g.moveTo(pts[0][0],pts[0][1]);
for(let q=1;q<4;q++)g.lineTo(pts[q][0],pts[q][1]);g.closePath();g.fill();g.strokeStyle=rgb(col,-0.55);
g.lineWidth=1;g.stroke();g.globalAlpha=1;}});}}
function seg(L,C,a,b,style,width,dash){const A=C.p(a),B=C.p(b);if(A[2]<1e-3||B[2]<1e-3)return;
L.push({z:0.5*(A[2]+B[2]),draw(g){g.strokeStyle=style;g.lineWidth=width;g.setLineDash(dash||[]);
g.beginPath();g.moveTo(A[0],A[1]);g.lineTo(B[0],B[1]);g.stroke();g.setLineDash([]);}});}
function arrow(g,C,a,vecw,style){const b=add(a,vecw),A=C.p(a),B=C.p(b);if(A[2]<1e-3||B[2]<1e-3)return 0;
let dx=B[0]-A[0],dy=B[1]-A[1];const len=Math.hypot(dx,dy);if(len<1)return 0;dx/=len;dy/=len;
const hl=Math.min(16,0.45*len+5),hw=0.55*hl,bx=B[0]-dx*hl,by=B[1]-dy*hl;
g.lineCap="round";g.strokeStyle="#fff";g.lineWidth=7;g.beginPath();g.moveTo(A[0],A[1]);g.lineTo(bx,by);g.stroke();
g.strokeStyle=style;g.lineWidth=4;g.beginPath();g.moveTo(A[0],A[1]);g.lineTo(bx,by);g.stroke();
g.beginPath();g.moveTo(B[0],B[1]);g.lineTo(bx-dy*hw,by+dx*hw);g.lineTo(bx+dy*hw,by-dx*hw);g.closePath();
g.fillStyle=style;g.fill();g.strokeStyle="#fff";g.lineWidth=1.5;g.stroke();g.lineCap="butt";return len;}
function label(g,x,y,dx,dy,text,color){g.font="600 12px system-ui,sans-serif";const w=g.measureText(text).width+6,h=16;
const n=Math.hypot(dx,dy)||1,ux=dx/n,uy=dy/n,cx=x+ux*(10+w/2),cy=y+uy*(10+h/2);
g.fillStyle="#ffffffd8";g.fillRect(cx-w/2,cy-h/2,w,h);g.fillStyle=color;g.textBaseline="middle";
g.fillText(text,cx-w/2+3,cy+1);g.textBaseline="alphabetic";}
function zone(v,d){if(!isFinite(d))return"#888";if(v.d_lim!==null&&d<=v.d_lim)return RED;
if(v.d_safe!==null&&d<v.d_safe)return AMBER;return GREEN;}
// ----------------------------------------------------------------- ground
function ground(g,C,v){const s=0.1,x0=Math.floor((lo[0]-0.1)/s)*s,x1=Math.ceil((hi[0]+0.1)/s)*s,
y0=Math.floor((lo[1]-0.1)/s)*s,y1=Math.ceil((hi[1]+0.1)/s)*s;g.lineWidth=1;g.strokeStyle="#9aa6b44d";
g.beginPath();for(let x=x0;x<=x1+1e-9;x+=s){const A=C.p([x,y0,0]),B=C.p([x,y1,0]);
if(A[2]>1e-3&&B[2]>1e-3){g.moveTo(A[0],A[1]);g.lineTo(B[0],B[1]);}}
for(let y=y0;y<=y1+1e-9;y+=s){const A=C.p([x0,y,0]),B=C.p([x1,y,0]);
if(A[2]>1e-3&&B[2]>1e-3){g.moveTo(A[0],A[1]);g.lineTo(B[0],B[1]);}}g.stroke();
const r=1.8*(v.radius[0]||0.05);g.fillStyle="#59636e";g.beginPath();
for(let i=0;i<=32;i++){const a=i/32*2*Math.PI,P=C.p([r*Math.cos(a),r*Math.sin(a),0]);
if(i)g.lineTo(P[0],P[1]);else g.moveTo(P[0],P[1]);}g.fill();
const o=[x0,y0,0],cols=["#c62828","#2e7d32","#1565c0"];
for(let i=0;i<3;i++){const e=[0,0,0];e[i]=0.1;const A=C.p(o),B=C.p(add(o,e));g.strokeStyle=cols[i];g.lineWidth=2;
g.beginPath();g.moveTo(A[0],A[1]);g.lineTo(B[0],B[1]);g.stroke();g.fillStyle=cols[i];
g.font="11px system-ui,sans-serif";g.fillText("xyz"[i],B[0]+2,B[1]-2);}}
// ----------------------------------------------------------------- render
let stats={};
function draw(view){const{v,c,hud}=view,dpr=window.devicePixelRatio||1;
const W=Math.max(1,Math.round(c.clientWidth*dpr)),H=Math.max(1,Math.round(c.clientHeight*dpr));
if(c.width!==W||c.height!==H){c.width=W;c.height=H;}const g=c.getContext("2d");
g.setTransform(1,0,0,1,0,0);g.clearRect(0,0,W,H);g.setTransform(dpr,0,0,dpr,0,0);
const C=camera(W/dpr,H/dpr),[i,fr]=frameAt(v,t),F=v.frames,L=[];
const st={arm:0,obstacles:0,forces:0,segments:0};
if(layers.ground)ground(g,C,v);
if(layers.arm)for(let j=0;j<v.k;j++){const a=vec(v.caps,6*v.k,6*j,i,fr,F),b=vec(v.caps,6*v.k,6*j+3,i,fr,F);
if(!fin(a)||!fin(b))continue;const len=Math.hypot(...sub(b,a)),r=v.radius[j];
capsule(L,C,a,b,r,ARM[v.link[j]%ARM.length],1,Math.ceil(len/(1.2*Math.max(r,0.01))));st.arm++;}
if(layers.arm)for(let j=0;j<v.J;j++){const p=vec(v.joints,3*v.J,3*j,i,fr,F);if(fin(p))sphere(L,C,p,v.joint_radius[j],JOINT,1,false);}
if(layers.obstacles)for(let j=0;j<v.m;j++){const s=v.obstacles[j],off=vec(v.offset,3*v.m,3*j,i,fr,F);st.obstacles++;
if(s.kind==="sphere")sphere(L,C,add(s.center,off),s.radius,OBST,0.88,true);
else if(s.kind==="capsule")capsule(L,C,add(s.a,off),add(s.b,off),s.radius,OBST,0.88,1);
else if(s.kind==="box")box(L,C,s,off,OBST,0.88);
else if(s.kind==="mesh")mesh(L,C,s,off,OBST,0.88);
else{const P=v.clouds[j],col=rgb(OBST,-0.25);for(let q=0;q<s.count;q++){const x=C.p([P[3*q]+off[0],P[3*q+1]+off[1],P[3*q+2]+off[2]]);
if(x[2]<1e-3)continue;const R=Math.max(1.2,Math.min(3,0.003*C.Fp/x[2]));
L.push({z:x[2],draw(g){g.fillStyle=col;g.fillRect(x[0]-R,x[1]-R,2*R,2*R);}});}}}
if(layers.path)for(let q=0;q+1<F;q++){const a=vec(v.ref,3,0,q,0,F),b=vec(v.ref,3,0,q+1,0,F);
if(fin(a)&&fin(b))seg(L,C,a,b,REF,2,[6,4]);}
if(layers.trail)for(let q=0;q<=i&&q+1<F;q++){const a=vec(v.ee,3,0,q,0,F),b=q<i?vec(v.ee,3,0,q+1,0,F):vec(v.ee,3,0,i,fr,F);
if(fin(a)&&fin(b))seg(L,C,a,b,TRAIL,2.2);}
L.sort((p,q)=>q.z-p.z);for(const p of L)p.draw(g);
let dmin=Infinity,ftot=0;
for(let j=0;j<v.m;j++){const d=scal(v.d,v.m,j,i,fr,F);if(isFinite(d))dmin=Math.min(dmin,d);
const pa=vec(v.pa,3*v.m,3*j,i,fr,F),po=vec(v.po,3*v.m,3*j,i,fr,F),fv=vec(v.force,3*v.m,3*j,i,fr,F);
const fm=Math.hypot(fv[0],fv[1],fv[2]);ftot+=fm;if(!fin(pa)||!fin(po))continue;
if(layers.distance){const A=C.p(po),B=C.p(pa),col=zone(v,d);if(A[2]>1e-3&&B[2]>1e-3){
g.lineCap="round";g.strokeStyle="#fff";g.lineWidth=5;g.beginPath();g.moveTo(A[0],A[1]);g.lineTo(B[0],B[1]);g.stroke();
g.strokeStyle=col;g.lineWidth=2.5;g.stroke();g.lineCap="butt";
for(const P of[A,B]){g.fillStyle=col;g.beginPath();g.arc(P[0],P[1],3.5,0,2*Math.PI);g.fill();
g.strokeStyle="#fff";g.lineWidth=1.2;g.stroke();}st.segments++;
if(layers.hud)label(g,A[0],A[1],A[0]-B[0]||-1,A[1]-B[1]||-1,"d = "+(1e3*d).toFixed(1)+" mm",col);}}
if(layers.force&&fm>0&&S.force_scale>0){const len=arrow(g,C,pa,mul(fv,S.force_scale),FORCE);
if(len>0){st.forces++;if(layers.hud){const T=C.p(add(pa,mul(fv,S.force_scale))),P=C.p(pa);
label(g,T[0],T[1],T[0]-P[0],T[1]-P[1],"f = "+fm.toFixed(fm<10?1:0)+" N",FORCE);}}}}
if(layers.trail||layers.path){const e=vec(v.ee,3,0,i,fr,F),r=vec(v.ref,3,0,i,fr,F);
if(layers.path&&fin(r)){const P=C.p(r);g.strokeStyle=REF;g.lineWidth=2;g.beginPath();g.arc(P[0],P[1],6,0,2*Math.PI);g.stroke();}
if(layers.trail&&fin(e)){const P=C.p(e);g.fillStyle=TRAIL;g.beginPath();g.arc(P[0],P[1],3.5,0,2*Math.PI);g.fill();}}
const em=v.emergency[Math.min(F-1,i+(fr>0.5?1:0))]>0.5;
hud.style.display=layers.hud?"":"none";
hud.innerHTML="<b>"+esc(v.name)+"</b>t = "+t.toFixed(2)+" s"+(v.m?" &middot; d<sub>min</sub> = "+(isFinite(dmin)?(1e3*dmin).toFixed(1)+" mm":"&ndash;")+
" &middot; &Sigma;f<sub>v</sub> = "+ftot.toFixed(1)+" N":"")+(em?"<span class=emg>EMERGENCY</span>":"");
st.dmin=dmin;st.ftot=ftot;st.emergency=em;stats[v.name]=st;}
function esc(s){return String(s).replace(/[&<>"]/g,c=>({"&":"&amp;","<":"&lt;",">":"&gt;",'"':"&quot;"}[c]));}
function render(){for(const w of views)draw(w);$("clock").textContent=t.toFixed(2)+" / "+S.duration.toFixed(2)+" s";
$("slider").value=String(Math.round(1000*t/(S.duration||1)));$("play").innerHTML=playing?"&#10074;&#10074;":"&#9654;";}
// --------------------------------------------------------------- playback
function loop(ts){if(!playing)return;if(last!==null)t+=speed*(ts-last)/1000;last=ts;
if(t>=S.duration){t=S.duration;playing=false;}render();if(playing)requestAnimationFrame(loop);}
function play(){if(t>=S.duration)t=0;playing=true;last=null;requestAnimationFrame(loop);render();}
function pause(){playing=false;render();}
function setTime(x){playing=false;t=Math.max(0,Math.min(S.duration,+x||0));render();return t;}
$("play").onclick=()=>playing?pause():play();
$("slider").oninput=e=>setTime(S.duration*e.target.value/1000);
$("speed").onchange=e=>{speed=+e.target.value;};
$("reset").onclick=()=>{cam=home();render();};
const ms=$("mode");ms.innerHTML=(V.length>1?"<option value='*'>side by side</option>":"")+V.map(v=>"<option>"+esc(v.name)+"</option>").join("");
ms.onchange=e=>{mode=e.target.value;buildViews();};
const names={arm:"arm",obstacles:"obstacles",distance:"closest points",force:"force",path:"reference",trail:"EE path",ground:"floor",hud:"labels"};
$("layers").innerHTML=Object.keys(layers).map(k=>"<label><input type=checkbox data-l="+k+" checked> "+names[k]+"</label>").join("");
for(const el of document.querySelectorAll("#layers input"))el.onchange=e=>{layers[e.target.dataset.l]=e.target.checked;render();};
const fs=S.force_scale,ref=fs>0?Math.pow(10,Math.round(Math.log10(0.1/fs))):0;
$("legend").innerHTML="<span><i class=sw style='background:"+rgb(ARM[0],0)+"'></i>arm (link capsules)</span>"+
"<span><i class=sw style='background:"+rgb(OBST,0)+"'></i>obstacle</span>"+
"<span><i class=sw style='background:"+GREEN+"'></i><i class=sw style='background:"+AMBER+"'></i><i class=sw style='background:"+RED+"'></i>closest points (d &ge; d<sub>safe</sub> / &lt; d<sub>safe</sub> / &le; d<sub>lim</sub>)</span>"+
"<span><i class=sw style='background:"+FORCE+"'></i>force f<sub>v</sub> n ("+(ref?(1e3*ref*fs).toFixed(0)+" mm = "+ref+" N":"&ndash;")+")</span>"+
"<span><i class=sw style='background:"+REF+"'></i>EE reference x<sub>d</sub></span><span><i class=sw style='background:"+TRAIL+"'></i>EE path</span>";
// ----------------------------------------------------------------- camera
let drag=null;
function attach(c){c.addEventListener("pointerdown",e=>{drag={x:e.clientX,y:e.clientY,pan:e.shiftKey||e.button!==0};
c.setPointerCapture(e.pointerId);e.preventDefault();});
c.addEventListener("pointermove",e=>{if(!drag)return;const dx=e.clientX-drag.x,dy=e.clientY-drag.y;drag.x=e.clientX;drag.y=e.clientY;
if(drag.pan){const C=camera(c.clientWidth,c.clientHeight),k=C.dist/C.Fp;cam.pan=add(cam.pan,add(mul(C.r,-dx*k),mul(C.u,dy*k)));}
else{cam.az-=dx*0.008;cam.el=Math.max(-0.2,Math.min(1.5,cam.el+dy*0.008));}render();});
c.addEventListener("pointerup",()=>{drag=null;});c.addEventListener("contextmenu",e=>e.preventDefault());
c.addEventListener("wheel",e=>{cam.zoom*=Math.exp(-0.001*e.deltaY);e.preventDefault();render();},{passive:false});
c.addEventListener("dblclick",()=>{cam=home();render();});}
document.addEventListener("keydown",e=>{if(e.target.tagName==="SELECT")return;
if(e.key===" "){e.preventDefault();playing?pause():play();}
else if(e.key==="ArrowRight")setTime(t+1/S.fps);else if(e.key==="ArrowLeft")setTime(t-1/S.fps);
else if(e.key==="Home")setTime(0);});
window.addEventListener("resize",render);
// ------------------------------------------------------------ scripting
const hp=new URLSearchParams(location.hash.slice(1));
if(hp.has("variant")&&V.some(v=>v.name===hp.get("variant")))mode=hp.get("variant");
ms.value=mode==="*"&&V.length===1?V[0].name:mode;if(V.length===1)mode="*";
buildViews();
window.replay={duration:S.duration,variants:V.map(v=>v.name),setTime,play,pause,
time:()=>t,playing:()=>playing,
setLayers(o){Object.assign(layers,o);for(const el of document.querySelectorAll("#layers input"))el.checked=!!layers[el.dataset.l];render();},
setMode(m){mode=m;ms.value=m;buildViews();},
setView(o){if(o.az!==undefined)cam.az=o.az*Math.PI/180;if(o.el!==undefined)cam.el=o.el*Math.PI/180;
if(o.zoom!==undefined)cam.zoom=o.zoom;render();},
info:()=>JSON.parse(JSON.stringify(stats)),ready:true};
if(hp.has("t"))setTime(parseFloat(hp.get("t")));else if(hp.get("autoplay")!=="0")play();
})();
