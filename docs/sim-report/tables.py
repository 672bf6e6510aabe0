# Prints the report's tables from the JSON files docs/sim-report/run.sh wrote to ./out (run from that directory's parent).
import json,math
def j(n): return json.load(open('out/'+n+'.json'))
name={'T61F':'6.1 FOC','T61I':'6.1 IOC','T62F':'6.2 FOC','T62I':'6.2 IOC','T74F':'7.4 FOC','T74I':'7.4 IOC','T75F':'7.5 FOC','T75I':'7.5 IOC'}
f=lambda x: 'not settled' if x is None else f'{x*1e3:.1f}'
for pre in ['step','steplong']:
  print(pre)
  for ax,cs in [('traverse',['T61F','T61I','T74F','T74I']),('elevation',['T62F','T62I','T75F','T75I'])]:
    for c in cs:
        s=j(f'{pre}_{ax}_{c}')['step']; m=s['metrics']
        sse = 'n/a' if m['steady_state_value'] is None else f"{m['steady_state_value']*180/math.pi:.3f}"
        print(f"| {ax} | table {name[c]} | {'yes' if s['stable'] else 'no'} | {m['overshoot_pct']:.1f} | {f(m['rise_time_s'])} | {f(m['settling_time_s'])} | {sse} | {s['indexes']['itse']:.3e} |")
print('stab')
for ax,p,cs in [('traverse','all',['T74F','T74I']),('traverse','yaw',['T74F','T74I']),('elevation','all',['T75F','T75I']),('elevation','pitch',['T75F','T75I'])]:
    print(ax,p,[round(j(f'stab_{ax}_{p}_{c}')['stabilization_mrad'],3) for c in cs])
print('dist')
for ax,cs in [('traverse',['T61F','T61I']),('elevation',['T62F','T62I'])]:
    for fr in [5,10,20,30,40]:
        print(ax,fr,[round(j(f'dist_{ax}_{fr}_{c}')['stabilization_mrad'],4) for c in cs])
import glob
r=[json.load(open(n))['real_time_factor'] for n in glob.glob('out/*.json')]
print('rtf min/median/max', min(r), sorted(r)[len(r)//2], max(r))
