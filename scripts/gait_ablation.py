#!/usr/bin/env python3
"""Every preset gait and each of its feedback parts turned off, seeds 1-5, 60 s each;
prints the "What each part of the presets bought" table of docs/measurements.md (markdown). Python 3 standard library only.
Usage: QUADCPG=path/to/quadcpg scripts/gait_ablation.py   (default: target/release/quadcpg)"""
import json, subprocess, os, concurrent.futures as cf
B=os.environ.get("QUADCPG", "target/release/quadcpg")
cases=[('walk',{}),('walk',{'footfall_gain':0}),('walk-diagonal',{}),('walk-diagonal',{'footfall_gain':0}),('trot',{}),('trot',{'load_gain':0}),('trot',{'footfall_gain':0}),('trot',{'placement_gain':0}),('trot',{'load_gain':0,'footfall_gain':0,'placement_gain':0}),('pace',{}),('pace',{'load_gain':0}),('pace',{'placement_gain':0}),('pace',{'load_gain':0,'placement_gain':0}),
('bound',{}),('bound',{'footfall_gain':0}),('gallop-transverse',{}),('gallop-transverse',{'load_gain':0}),('gallop-transverse',{'footfall_gain':0}),
('gallop-rotary',{}),('gallop-rotary',{'footfall_gain':0}),('pronk',{}),('pronk',{'placement_gain':0})]
def toml(c):
    g=''.join('%s = %s\n'%(k,v) for k,v in c.items() if k!='load_gain')
    t='[gait]\n'+g
    if 'load_gain' in c: t+='[feedback]\nload_gain = %s\n'%c['load_gain']
    return t
def run(arg):
    (g,c),sd=arg; tag=abs(hash((g,json.dumps(c),sd)))
    f='/tmp/ab_%d.toml'%tag; o='/tmp/ab_%d.json'%tag
    open(f,'w').write(toml(c))
    if os.path.exists(o): os.remove(o)
    subprocess.run([B,'run','--gait',g,'--duration','60','--seed',str(sd),'--no-record','--quiet','--config',f,'--summary-json',o],capture_output=True)
    s=json.load(open(o)); os.remove(o); os.remove(f); return s
jobs=[(cs,sd) for cs in cases for sd in range(1,6)]
with cf.ThreadPoolExecutor(2) as ex: res=list(ex.map(run,jobs))
print('| gait | off | falls (seeds 1-5) | speed [m/s] | worst footfall error [cycle] | touchdowns per cycle (min-max) | worst yaw [deg] | CoT | verdict ok |')
print('|---|---|---|---|---|---|---|---|---|')
for i,(g,c) in enumerate(cases):
    rs=res[5*i:5*i+5]
    falls=[r['fell_at_s'] for r in rs if r['fell_at_s']]
    ok=[r for r in rs if not r['fell_at_s']]
    def ffw(r): return max(abs(x) if x is not None else 1 for x in r['footfall_error_cycles'])
    tp=[x for r in ok for x in r['touchdowns_per_cycle']]
    cot=[r['cost_of_transport'] for r in ok if r['cost_of_transport']]
    print('| %s | %s | %s | %s | %s | %s | %s | %s | %d/5 |'%(g, ', '.join('%s'%k for k in c) or '(preset)',
      ('%d (at %s s)'%(len(falls), ', '.join('%.0f'%f for f in falls))) if falls else '0',
      '%.2f'%(sum(r['mean_forward_speed_mps'] for r in ok)/len(ok)) if ok else '-',
      '%.3f'%max(ffw(r) for r in ok) if ok else '-',
      ('%.2f-%.2f'%(min(tp),max(tp))) if tp else '-',
      '%.1f'%max(abs(r['yaw_change_deg']) for r in ok) if ok else '-',
      '%.2f'%(sum(cot)/len(cot)) if cot else '-', sum(r['gait_ok'] for r in rs)))
